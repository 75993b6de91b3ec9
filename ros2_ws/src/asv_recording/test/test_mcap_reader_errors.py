"""Damaged MCAP files: a clear BagReadError, or the complete chunks when truncation is allowed."""

from __future__ import annotations

import random

import pytest
from rclpy.serialization import serialize_message

from asv_msgs.msg import PolicySensitivity, VesselState
from asv_recording.bag_reader import BagReadError, read_episode, read_raw
from asv_recording.mcap_episode_writer import McapEpisodeWriter

TOPICS = {"/vessel_state": "asv_msgs/msg/VesselState", "/ps": "asv_msgs/msg/PolicySensitivity"}
STEPS = 40


@pytest.fixture
def recording(tmp_path):
    path = tmp_path / "episode_0001.mcap"
    writer = McapEpisodeWriter(path, TOPICS, chunk_size=2048)
    for k in range(STEPS):
        writer.write("/vessel_state", serialize_message(VesselState(episode=1, step=k)), k)
        sens = PolicySensitivity(episode=1, step=k, rows=14, cols=5)
        sens.policy_sensitivity = [0.01 * k] * 70
        writer.write("/ps", serialize_message(sens), k)
    writer.close()
    return path


def damaged(path, data, name="damaged.mcap"):
    out = path.parent / name
    out.write_bytes(bytes(data))
    return out


def test_intact__complete(recording):
    episode = read_raw(recording)
    assert episode.complete and episode.problem is None
    assert episode.counts() == {"/vessel_state": STEPS, "/ps": STEPS}


@pytest.mark.parametrize("fraction", [0.5, 0.25, 0.75, 0.97])
def test_random_bytes_overwritten__clear_error(recording, fraction):
    data = bytearray(recording.read_bytes())
    at = int(len(data) * fraction)
    data[at : at + 8] = random.Random(at).randbytes(8)
    bad = damaged(recording, data)
    with pytest.raises(BagReadError) as err:
        read_raw(bad)
    assert err.value.path == bad and str(bad) in str(err.value)
    assert any(w in err.value.problem for w in ("CRC", "malformed", "unknown", "truncated"))
    with pytest.raises(BagReadError):
        read_episode(bad, allow_truncated=True)  # corruption is not forgiven


def test_every_single_bit_flip_is_detected(recording):
    data = recording.read_bytes()
    rng = random.Random(7)
    for offset in rng.sample(range(len(data)), 200):
        flipped = bytearray(data)
        flipped[offset] ^= 1 << rng.randrange(8)
        with pytest.raises(BagReadError):
            read_raw(damaged(recording, flipped))


def test_truncated_to_half__error_or_complete_chunks(recording):
    data = recording.read_bytes()
    half = damaged(recording, data[: len(data) // 2])
    with pytest.raises(BagReadError, match="incomplete: .*truncated"):
        read_raw(half)
    full = read_raw(recording).messages
    partial = read_raw(half, allow_truncated=True)
    assert not partial.complete and "truncated" in partial.problem
    assert 0 < len(partial.messages) < len(full)
    assert partial.messages == full[: len(partial.messages)]  # whole chunks, in order
    states = read_episode(half, allow_truncated=True)["/vessel_state"]
    assert [m.step for _, m in states] == list(range(len(states)))


@pytest.mark.parametrize("cut", [0, 5, 8, 20])
def test_truncated_before_any_chunk__no_messages(recording, cut):
    short = damaged(recording, recording.read_bytes()[:cut])
    with pytest.raises(BagReadError, match="incomplete"):
        read_raw(short)
    assert read_raw(short, allow_truncated=True).messages == []


def test_summary_truncated__every_message_with_allow_truncated(recording):
    data = recording.read_bytes()
    short = damaged(recording, data[:-30])
    with pytest.raises(BagReadError, match="incomplete"):
        read_raw(short)
    assert len(read_raw(short, allow_truncated=True).messages) == 2 * STEPS


def test_not_mcap_and_missing(tmp_path):
    with pytest.raises(BagReadError, match="not an MCAP file"):
        read_raw(damaged(tmp_path / "x", b"hello world, not mcap", "text.mcap"))
    with pytest.raises(BagReadError, match="cannot read"):
        read_raw(tmp_path / "missing.mcap")
