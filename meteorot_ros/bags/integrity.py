"""Is a bag whole?  ``check_bag`` tells, ``IncompleteBagError`` refuses.

A bag is complete when every .mcap file ends with its summary section and
footer (and closing magic), and -- for a bag folder -- its metadata.yaml
exists, is readable, lists exactly the .mcap files there and counts what
they hold (in total, per file and per topic).  A bare .mcap given alone
needs no metadata.yaml (the file embeds a copy); one lying beside it must
agree with it.

``check_bag(path)`` returns a ``BagIntegrity``: the readable files, the
problems found, and how many messages can be read (complete files: from
their summary; incomplete ones: by scanning their complete chunks).  Its
``error_line`` is the one line an ``IncompleteBagError`` carries: what is
missing, how many messages could be read, and ``meteorot bag repair BAG``.
The reader calls it before reading (``read_bag``/``bag_info`` raise unless
``allow_incomplete=True``); repair reads the files itself and does not.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from meteorot_ros.bags.conventions import METADATA_FILE
from meteorot_ros.bags.errors import BagError, IncompleteBagError
from meteorot_ros.bags.metadata import read_metadata
from meteorot_ros.bags.scan import FileSummary, fast_summary, summarise

__all__ = ["BagIntegrity", "IncompleteBagError", "check_bag", "require_complete"]

REPAIR_COMMAND = "meteorot bag repair"
ALLOW_OPTION = "--allow-incomplete"


@dataclass(frozen=True)
class BagIntegrity:
    path: Path                          # the folder (or the .mcap given)
    files: tuple[Path, ...]             # the .mcap files that exist, in bag order
    problems: tuple[str, ...]           # empty when the bag is complete
    readable_messages: int              # messages that can be read from the files
    lost_bytes: int = 0                 # bytes after the last readable record
    summaries: dict[Path, FileSummary] = field(default_factory=dict, repr=False,
                                               compare=False)

    @property
    def complete(self) -> bool:
        return not self.problems

    @property
    def error_line(self) -> str:
        """One line: what is missing, what can be read, how to repair it."""
        return (f"bag {str(self.path)!r} is incomplete: {'; '.join(self.problems)}; "
                f"{self.readable_messages:,} message{'s' if self.readable_messages != 1 else ''}"
                f" could be read; repair it with `{REPAIR_COMMAND} {self.path}` "
                f"(or read what is there with {ALLOW_OPTION})")

    @property
    def warning_line(self) -> str:
        """One line for a reader told to go on (--allow-incomplete)."""
        return (f"bag {str(self.path)!r} is incomplete ({'; '.join(self.problems)}); "
                f"reading the {self.readable_messages:,} message"
                f"{'s' if self.readable_messages != 1 else ''} there "
                f"(`{REPAIR_COMMAND} {self.path}` makes it whole)")


def _file_problem(summary: FileSummary) -> str:
    name = summary.path.name
    error = summary.error or ""
    if summary.in_summary:
        return (f"{name} ends before its footer (its summary section is cut short or "
                f"missing)")
    if error.startswith("unreadable record"):
        return (f"{name} has an unreadable record at byte {summary.good_bytes:,} "
                f"({error}; nothing after it is read, no footer)")
    if error == "file ends without a footer":
        return f"{name} ends after its last complete record (no summary section, no footer)"
    if "magic" in error:
        return f"{name} ends inside the MCAP magic (no records at all)"
    if error:
        return (f"{name} ends mid-chunk at byte {summary.good_bytes:,} (a record cut "
                f"short; no summary section, no footer)")
    return f"{name} has a footer but no closing magic"


def _names(items: list[str], limit: int = 3) -> str:
    shown = ", ".join(items[:limit])
    return shown + (f" and {len(items) - limit} more" if len(items) > limit else "")


def check_bag(path: str | os.PathLike) -> BagIntegrity:
    """Whether a bag folder or .mcap file is whole, and what can be read.

    Raises BagError for what is no bag at all (missing path, no .mcap file,
    not an MCAP file, another profile)."""
    path = Path(path)
    if path.is_file():
        folder, bare = path.parent, True
    elif path.is_dir():
        folder, bare = path, False
    else:
        raise BagError(f"bag {str(path)!r} does not exist")
    problems: list[str] = []

    meta = None
    if (folder / METADATA_FILE).is_file():
        try:
            meta = read_metadata(folder)
        except BagError as exc:
            problems.append(f"its metadata.yaml is unreadable ({' '.join(str(exc).split())})")
    elif not bare:
        problems.append(f"no {METADATA_FILE}")

    listed: list[str] | None = None
    if meta is not None:
        raw = meta.get("relative_file_paths")
        if isinstance(raw, list):
            listed = [Path(str(p)).name for p in raw]
        else:
            problems.append(f"{METADATA_FILE} lists no files (relative_file_paths)")

    if bare:
        files = [path]
        if listed is not None and path.name not in listed:
            listed = None           # a metadata.yaml about other files: not this one's
    else:
        on_disk = sorted(p.name for p in folder.glob("*.mcap") if p.is_file())
        if listed is not None:
            missing = [n for n in listed if n not in on_disk]
            unlisted = [n for n in on_disk if n not in listed]
            if missing:
                problems.append(f"{METADATA_FILE} lists {_names(missing)}, which "
                                f"{'is' if len(missing) == 1 else 'are'} missing")
            if unlisted:
                problems.append(f"{_names(unlisted)} {'is' if len(unlisted) == 1 else 'are'}"
                                f" not listed in {METADATA_FILE}")
            names = [n for n in listed if n in on_disk] + unlisted
        else:
            names = on_disk
        if not names:
            raise BagError(f"bag folder {str(path)!r} holds no .mcap file"
                           + (f" ({METADATA_FILE} lists {_names(listed)})" if listed else ""))
        files = [folder / n for n in names]

    summaries: dict[Path, FileSummary] = {}
    readable = lost = 0
    for file in files:
        summary = fast_summary(file)
        if summary is None:
            summary = summarise(file)      # raises BagError for a non-MCAP file
            if not summary.complete:
                problems.append(_file_problem(summary))
                lost += summary.lost_bytes
        summaries[file] = summary
        readable += summary.count

    if meta is not None and listed is not None:
        problems.extend(_count_problems(meta, summaries, bare))
    problems = [" ".join(p.split()) for p in problems]       # each fits on the one line
    return BagIntegrity(path=path, files=tuple(files), problems=tuple(problems),
                        readable_messages=readable, lost_bytes=lost, summaries=summaries)


def _as_int(value) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def _count_problems(meta: dict, summaries: dict[Path, FileSummary], bare: bool) -> list[str]:
    """Where metadata.yaml's message counts disagree with the files."""
    out: list[str] = []
    by_name = {p.name: s for p, s in summaries.items()}
    entries = meta.get("files") if isinstance(meta.get("files"), list) else []
    wrong_files = []
    for entry in entries:
        if not isinstance(entry, dict):
            continue
        name = Path(str(entry.get("path", ""))).name
        said = _as_int(entry.get("message_count"))
        if name in by_name and said is not None and said != by_name[name].count:
            wrong_files.append(f"{name} {said:,} (the file holds {by_name[name].count:,})")
    if wrong_files:
        out.append(f"{METADATA_FILE} counts the messages of {_names(wrong_files, 2)}")
    if bare:
        return out                  # the totals cover files not given
    said = _as_int(meta.get("message_count"))
    total = sum(s.count for s in summaries.values())
    if said is not None and said != total:
        out.append(f"{METADATA_FILE} counts {said:,} messages, the files hold {total:,}")
    held: dict[str, int] = {}
    for summary in summaries.values():
        for cid, chan in summary.channels.items():
            held[chan.topic] = held.get(chan.topic, 0) + summary.counts.get(cid, 0)
    wrong_topics = []
    for item in meta.get("topics_with_message_count") or []:
        if not isinstance(item, dict) or not isinstance(item.get("topic_metadata"), dict):
            continue
        topic = str(item["topic_metadata"].get("name", ""))
        n = _as_int(item.get("message_count"))
        if n is not None and n != held.get(topic, 0):
            wrong_topics.append(f"{topic} {n:,} (the files hold {held.get(topic, 0):,})")
    if wrong_topics:
        out.append(f"{METADATA_FILE} counts {_names(wrong_topics, 2)}")
    return out


def require_complete(path: str | os.PathLike, allow_incomplete: bool = False
                     ) -> BagIntegrity:
    """check_bag, raising IncompleteBagError unless the bag is complete or
    ``allow_incomplete``."""
    integrity = check_bag(path)
    if not integrity.complete and not allow_incomplete:
        raise IncompleteBagError(integrity.error_line, integrity)
    return integrity

