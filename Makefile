# meteorot_ros -- set-up, main job, tests.
#
#   make run    creates the venv on first use, then runs the main job
#   make test   creates the venv on first use, then runs the test suite
#
# The venv is an ament prefix (the ros-jazzy-* wheels, extra "ros"): AMENT_PREFIX_PATH points
# at it so that ament_index finds the installed package and its share/.

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

export AMENT_PREFIX_PATH := $(abspath $(VENV))
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: venv run test test-all bench shapes tables golden-bag clean

$(STAMP): setup.py package.xml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt ".[ros,test]"
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(PY) -m meteorot_ros.cli run

test: $(STAMP)
	$(PY) -m pytest -m "not slow" -q

test-all: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) -m meteorot_ros.cli bench --out bench.json

# the direction tables shipped in tables/ (README: "Direction tables on disk");
# rerun after changing the table-building code (test_shipped_tables.py says so)
tables: $(STAMP)
	$(PY) -m meteorot_ros.cli tables build --workers 2

# the reference bag of test/ros/test_golden_bag.py: one `meteorot run` of the
# test population (4 meteoroids, seed 7); rerun only after a deliberate
# change of the physics or the streams, and say so in the commit
golden-bag: $(STAMP)
	$(PY) test/ros/make_golden_bag.py test/data/golden_bag

clean:
	rm -rf build install log out .pytest_cache
	find meteorot_ros -name '*.nbi' -delete -o -name '*.nbc' -delete   # numba's caches (kept fresh by physics/kernel_cache.py; this removes them)
