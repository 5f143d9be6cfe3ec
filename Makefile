# meteorot_ros -- set-up, main job, tests.
#
#   make run    creates the venv on first use, then runs the main job
#   make test   creates the venv on first use, then runs the test suite
#   make viewer-screenshots   a bag in Lichtblick (headless Chromium) -> docs/viewer/*.png
#
# The venv is an ament prefix (the ros-jazzy-* wheels, extra "ros"): AMENT_PREFIX_PATH points
# at it so that ament_index finds the installed package and its share/.

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

export AMENT_PREFIX_PATH := $(abspath $(VENV))
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: venv run test test-all bench shapes tables golden-bag viewer-screenshots clean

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

# the direction tables shipped in tables/ (docs/reference/direction_tables.md);
# rerun after changing the table-building code (test_shipped_tables.py says so)
tables: $(STAMP)
	$(PY) -m meteorot_ros.cli tables build --workers 2

# the reference bag of test/ros/test_golden_bag.py: one `meteorot run` of the
# test population (4 meteoroids, seed 7); rerun only after a deliberate
# change of the physics or the streams, and say so in the commit
golden-bag: $(STAMP)
	$(PY) test/ros/make_golden_bag.py test/data/golden_bag

# screenshots of a fresh bag in a real viewer (Lichtblick, the open-source
# Foxglove, in headless Chromium) with the shipped layout, into docs/viewer/;
# tools/viewer_screenshots.py says what it needs (a built Lichtblick web app,
# LICHTBLICK_WEB; Debian's chromium)
viewer-screenshots: $(STAMP)
	$(PY) -m pip install --quiet "playwright>=1.40"
	$(PY) tools/viewer_screenshots.py --out docs/viewer

clean:
	rm -rf build install log out .pytest_cache
	find meteorot_ros -name '*.nbi' -delete -o -name '*.nbc' -delete   # numba's caches (kept fresh by physics/kernel_cache.py; this removes them)
