"""The campaign folder: campaign.json, the Parquet results, the lock.

The results are a Parquet dataset, the folder `<out>/results.parquet/`
(`pandas.read_parquet` reads it whole). Every completed batch of meteoroids
becomes one part file `part-c<config>-i<first>-<stop>.parquet`, written to a
hidden temporary file and renamed into place (atomic on POSIX), by the
coordinating process only. A campaign killed at any moment -- SIGKILL
included -- therefore leaves only complete part files; the part names say
exactly which meteoroids are done. `campaign.json` (the manifest) records the
configuration and its fingerprint, and is replaced atomically too. A lock
file stops two coordinators from writing to the same folder.

`compact` merges each configuration's contiguous parts into one part (a
2,000-per-configuration study leaves thousands of small files; one part per
run of indices is what one archives or commits). It writes the merged part
first and removes the parts it covers after; a part whose indices lie inside
another part of the same configuration is the same meteoroids (same seed,
same rows), so a compaction killed between the two steps leaves a folder that
reads and resumes as before, and the next compaction removes the leftovers.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

from .errors import CampaignError, CampaignWriteError

CAMPAIGN_FILE = "campaign.json"
RESULTS_DIR = "results.parquet"
LOCK_FILE = ".campaign.lock"
PART_PATTERN = re.compile(r"^part-c(\d+)-i(\d+)-(\d+)\.parquet$")
EXTRA_COLUMNS = ("configuration", "index")
# version of the results' columns, recorded in campaign.json: 2 added
# release_direction_x/y/z (the flights, and so the fingerprint, are unchanged);
# a folder without it holds version-1 parts
RESULTS_SCHEMA = 2


@dataclass(frozen=True)
class Batch:
    configuration: int
    start: int
    stop: int                       # exclusive

    @property
    def indices(self) -> range:
        return range(self.start, self.stop)

    @property
    def size(self) -> int:
        return self.stop - self.start

    @property
    def filename(self) -> str:
        return f"part-c{self.configuration:03d}-i{self.start:07d}-{self.stop:07d}.parquet"


def result_columns() -> list[str]:
    from meteorot_ros.physics.final_state import FinalState
    return FinalState.field_names() + list(EXTRA_COLUMNS)


class ResultsStore:
    """The campaign folder: campaign.json, the Parquet part files, the lock."""

    def __init__(self, out_dir):
        self.root = Path(out_dir)
        self.results = self.root / RESULTS_DIR

    @property
    def manifest_path(self) -> Path:
        return self.root / CAMPAIGN_FILE

    def exists(self) -> bool:
        return self.manifest_path.is_file()

    def read_manifest(self) -> dict:
        if not self.exists():
            raise CampaignError(f"{self.root}: not a campaign folder (no {CAMPAIGN_FILE})")
        return json.loads(self.manifest_path.read_text())

    def write_manifest(self, manifest: dict) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        _atomic_write_bytes(self.manifest_path,
                            (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode())

    def _parts(self) -> list[Batch]:
        """Every part file's batch, from the names (covered ones included)."""
        if not self.results.is_dir():
            return []
        out = []
        for p in sorted(self.results.iterdir()):
            m = PART_PATTERN.match(p.name)
            if m:
                out.append(Batch(int(m.group(1)), int(m.group(2)), int(m.group(3))))
        return out

    def batches(self) -> list[Batch]:
        """The completed batches, from the part file names; a part inside another
        part of its configuration (left by a killed `compact`) is not counted."""
        parts = self._parts()
        covered = _covered(parts)
        return [b for b in parts if b not in covered]

    def compact(self) -> tuple[int, int]:
        """Merge each configuration's runs of contiguous parts into one part file
        each; returns (part files before, after). Rows are unchanged, bit for bit."""
        import pandas as pd
        before = self._parts()
        runs: list[list[Batch]] = []
        for b in self.batches():
            if runs and runs[-1][-1].configuration == b.configuration \
                    and runs[-1][-1].stop == b.start:
                runs[-1].append(b)
            else:
                runs.append([b])
        for run in runs:
            merged = Batch(run[0].configuration, run[0].start, run[-1].stop)
            if len(run) > 1:
                frame = pd.concat([pd.read_parquet(self.results / b.filename) for b in run],
                                  ignore_index=True)
                if len(frame) != merged.size:
                    raise CampaignError(f"{self.results}: parts of {merged} hold {len(frame)} rows")
                self._write_frame(merged, frame)
        for b in _covered(self._parts()):
            (self.results / b.filename).unlink()
        _fsync_dir(self.results)
        return len(before), len(self._parts())

    def completed(self) -> dict[int, set]:
        done: dict[int, set] = {}
        for b in self.batches():
            done.setdefault(b.configuration, set()).update(b.indices)
        return done

    def clean_temporaries(self) -> int:
        """Remove half-written temporary files a killed run left behind."""
        n = 0
        if self.results.is_dir():
            for p in self.results.iterdir():
                if p.name.startswith(".tmp-"):
                    p.unlink(missing_ok=True)
                    n += 1
        return n

    def write_batch(self, batch: Batch, rows: list[dict]) -> Path:
        import pandas as pd
        if len(rows) != batch.size:
            raise RuntimeError(f"batch {batch} returned {len(rows)} rows")
        self._write_frame(batch, pd.DataFrame(rows, columns=result_columns()))
        return self.results / batch.filename

    def _write_frame(self, batch: Batch, frame) -> None:
        """Write one part file atomically (a hidden temporary file, renamed)."""
        self.results.mkdir(parents=True, exist_ok=True)
        target = self.results / batch.filename
        tmp = self.results / f".tmp-{batch.filename}.{os.getpid()}"
        try:
            with open(tmp, "wb") as handle:
                frame.to_parquet(handle, index=False, engine="pyarrow")
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(tmp, target)
        except OSError as exc:
            # a full disk: the part is not written; what is checkpointed stays,
            # and a later run (after space is freed) resumes with this batch
            tmp.unlink(missing_ok=True)
            kept = len(self.batches())
            raise CampaignWriteError(
                exc.errno, f"cannot write campaign results {target}: "
                f"{exc.strerror or exc}; the {len(frame)} meteoroid(s) of that batch "
                f"are not saved, the {kept} part file(s) already written are kept; "
                f"free some space and run the campaign again to resume") from None
        _fsync_dir(self.results)

    def read(self):
        """Every stored row as one DataFrame, sorted by (configuration, index)."""
        import pandas as pd
        parts = [self.results / b.filename for b in self.batches()]
        if not parts:
            return pd.DataFrame(columns=result_columns())
        frame = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
        dup = frame.duplicated(["configuration", "index"])
        if dup.any():
            raise CampaignError(f"{self.results}: {int(dup.sum())} duplicated meteoroids "
                                f"(overlapping part files)")
        return frame.sort_values(["configuration", "index"], kind="stable",
                                 ignore_index=True)

    @contextlib.contextmanager
    def lock(self):
        import fcntl
        self.root.mkdir(parents=True, exist_ok=True)
        handle = open(self.root / LOCK_FILE, "w")
        try:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                raise CampaignError(f"{self.root}: another campaign is writing to this folder "
                                    f"(lock held)") from None
            yield
        finally:
            handle.close()


def _covered(parts: list[Batch]) -> set:
    """The parts whose indices all lie in a larger part of their configuration."""
    out, reach = set(), {}
    for b in sorted(parts, key=lambda b: (b.configuration, b.start, -b.stop)):
        if reach.get(b.configuration, -1) >= b.stop:
            out.add(b)
        reach[b.configuration] = max(reach.get(b.configuration, -1), b.stop)
    return out


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".tmp-{path.name}.{os.getpid()}")
    with open(tmp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
