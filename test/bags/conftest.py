"""Fixtures of the bag tests: the message plan and one complete bag."""

import pytest

from bag_samples import message_plan, write_bag


@pytest.fixture(scope="module")
def plan():
    return message_plan()


@pytest.fixture(scope="module")
def complete_bag(tmp_path_factory, plan):
    folder = tmp_path_factory.mktemp("bags") / "run1"
    # chunks end by size only (no flush_interval_s): the layout test_full_disk
    # compares with does not depend on how fast the plan was written
    writer = write_bag(folder, plan, chunk_size=4096, flush_interval_s=None)
    assert writer.closed
    return folder
