"""Fixtures of the bag tests: the message plan and one complete bag."""

import pytest

from bag_samples import message_plan, write_bag


@pytest.fixture(scope="module")
def plan():
    return message_plan()


@pytest.fixture(scope="module")
def complete_bag(tmp_path_factory, plan):
    folder = tmp_path_factory.mktemp("bags") / "run1"
    writer = write_bag(folder, plan, chunk_size=4096)
    assert writer.closed
    return folder
