"""The robot file's `tm.commissioned` block: its schema, and the copy `suture commission --write` makes."""

from __future__ import annotations

import pytest

from suturecli.errors import TaskError
from suturecli.model.robot import load_robot, load_robot_config
from suturecli.spec.resources import resolve_robot_file
from suturecli.workflows.commission_job import commissioned_robot_text, write_commissioned_robot

BLOCK = {"date": "2026-12-20T12:00:00Z", "tmsta_keeps_node_alive": True, "data_timeout_s": 0.1024,
         "node_exit_stops_motion": True, "node_exit_stop_s": 0.16, "stop_clear_all_option": 0, "stop_reply_s": 0.02,
         "tag_push": True, "stale_tags_after_stop": False, "min_points_per_packet": 4, "status_block_read": False,
         "ok": True}


def test_bundled_robot_is_not_commissioned():
    assert load_robot("tm5-700-lnd").config.tm.commissioned is None


def test_write_adds_the_block_keeps_the_rest_and_replaces_it_the_second_time(tmp_path):
    source = resolve_robot_file("tm5-700-lnd")
    target = tmp_path / "sub" / "robot.yaml"
    write_commissioned_robot(source, target, BLOCK)
    first = target.read_text()
    assert load_robot(str(target)).config.tm.commissioned.model_dump() == BLOCK
    again = dict(BLOCK, ok=False, node_exit_stops_motion=False, date="2026-12-21T08:00:00Z")
    write_commissioned_robot(target, target, again)  # commissioning the copy again, in place
    text = target.read_text()
    assert text.count("commissioned:") == 1 and load_robot(str(target)).config.tm.commissioned.ok is False
    assert first.splitlines()[:4] == text.splitlines()[:4]  # the header comments stay


@pytest.mark.parametrize("key, value, needle", [("stop_clear_all_option", 3, "stop_clear_all_option"),
                                                 ("min_points_per_packet", 0, "min_points_per_packet"),
                                                 ("bogus", 1, "bogus"), ("date", "yesterday", "date")])
def test_a_bad_commissioned_block_is_exit_2_naming_the_key(tmp_path, key, value, needle):
    path = tmp_path / "robot.yaml"
    path.write_text(commissioned_robot_text(resolve_robot_file("tm5-700-lnd"), {**BLOCK, key: value}))
    with pytest.raises(TaskError, match=needle):
        load_robot_config(path)
