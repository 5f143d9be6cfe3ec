"""Record the golden bag of the regression tests: `make golden-bag`.

    python test/ros/make_golden_bag.py [OUT]      (default test/data/golden_bag)

One `meteorot run` of the test population -- exactly the run of the
`pipeline_run` fixture (ros_helpers.meteorot_run: 4 meteoroids, seed 7, the
generated rock of conftest.rock_mesh, TEST_SETTINGS) -- over real DDS kept on
this host, and its bag copied to OUT. Rerun it only after a deliberate change
of the physics or of the streams, and say so in the commit;
test/ros/test_golden_bag.py then checks every fresh run against it with
`meteorot bag-diff`.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from ros_helpers import DATA, ROOT, dds, meteorot_run  # noqa: E402

GOLDEN_BAG = DATA / "golden_bag"


def rock(folder: Path) -> Path:
    """The rock of conftest.rock_mesh."""
    from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh
    path = folder / "rock.ply"
    perturbed_icosphere_mesh(seed=3, subdivisions=3).export(path)
    return path


def main(argv) -> int:
    target = Path(argv[0]) if argv else GOLDEN_BAG
    claim = dds.claim_domain_id()
    try:
        env = dict(os.environ)
        paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *paths])
        env.pop("METEOROT_IN_NETNS", None)
        env = dds.isolated_env(claim.domain_id, base=env)
        with tempfile.TemporaryDirectory(prefix="meteorot-golden-") as tmp:
            tmp = Path(tmp)
            shapes = tmp / "shapes"
            shapes.mkdir()
            meteorot_run(tmp / "run", env, rock(shapes))
            if target.exists():
                shutil.rmtree(target)
            shutil.copytree(tmp / "run" / "bag", target)
    finally:
        claim.release()
    size = sum(p.stat().st_size for p in target.iterdir())
    print(f"golden bag: {target} ({size / 1024:.0f} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
