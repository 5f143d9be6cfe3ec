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
"""

from __future__ import annotations

import contextlib
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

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
            raise ValueError(f"{self.root}: not a campaign folder (no {CAMPAIGN_FILE})")
        return json.loads(self.manifest_path.read_text())

    def write_manifest(self, manifest: dict) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        _atomic_write_bytes(self.manifest_path,
                            (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode())

    def batches(self) -> list[Batch]:
        """The completed batches, from the part file names."""
        if not self.results.is_dir():
            return []
        out = []
        for p in sorted(self.results.iterdir()):
            m = PART_PATTERN.match(p.name)
            if m:
                out.append(Batch(int(m.group(1)), int(m.group(2)), int(m.group(3))))
        return out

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
        self.results.mkdir(parents=True, exist_ok=True)
        frame = pd.DataFrame(rows, columns=result_columns())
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
            raise OSError(exc.errno, f"cannot write campaign results {target}: "
                          f"{exc.strerror or exc}; the {len(rows)} meteoroid(s) of that batch "
                          f"are not saved, the {kept} part file(s) already written are kept; "
                          f"free some space and run the campaign again to resume") from None
        _fsync_dir(self.results)
        return target

    def read(self):
        """Every stored row as one DataFrame, sorted by (configuration, index)."""
        import pandas as pd
        parts = [self.results / b.filename for b in self.batches()]
        if not parts:
            return pd.DataFrame(columns=result_columns())
        frame = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
        dup = frame.duplicated(["configuration", "index"])
        if dup.any():
            raise ValueError(f"{self.results}: {int(dup.sum())} duplicated meteoroids "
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
                raise ValueError(f"{self.root}: another campaign is writing to this folder "
                                 f"(lock held)") from None
            yield
        finally:
            handle.close()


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
