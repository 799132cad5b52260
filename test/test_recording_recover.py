"""``recover``: every complete chunk of a cut-off file ends up in a finished file."""

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader

from wmr_dualloop.recording.recover import recover
from wmr_dualloop.recording.writer import Recorder, RecordingError

QOS = [{'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
        'durability': 'volatile', 'deadline': {'sec': 0, 'nsec': 0},
        'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'automatic',
        'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
        'avoid_ros_namespace_conventions': False}]


@pytest.fixture(scope='module')
def finished(tmp_path_factory):
    """A finished file of 40 small chunks; return (path, [log times])."""
    path = tmp_path_factory.mktemp('recover') / 'full.mcap'
    recorder = Recorder(path, metadata={'config_yaml': 'a: 1'})
    recorder.add_topic('/clock', 'rosgraph_msgs/msg/Clock', QOS)
    times = []
    for chunk in range(40):
        for i in range(25):
            t = (chunk * 25 + i) * 10 ** 7
            # a Clock message: CDR header + sec + nanosec
            data = b'\x00\x01\x00\x00' + (t // 10 ** 9).to_bytes(4, 'little') + \
                (t % 10 ** 9).to_bytes(4, 'little')
            recorder.write('/clock', data, t)
            times.append(t)
        recorder.flush()
    recorder.close()
    return path, times


def chunk_ends(path):
    """File offsets just after each chunk (and its message index)."""
    ends = []
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        for index in reader.get_summary().chunk_indexes:
            ends.append(index.chunk_start_offset + index.chunk_length
                        + index.message_index_length)
    return ends


def log_times(path):
    with open(path, 'rb') as stream:
        return [m.log_time for _, _, m in make_reader(stream).iter_messages(
            log_time_order=False)]


def test_a_complete_file_is_copied_whole(finished, tmp_path):
    path, times = finished
    result = recover(path, tmp_path / 'copy.mcap')
    assert result.complete and result.messages == len(times)
    assert log_times(tmp_path / 'copy.mcap') == times
    with open(tmp_path / 'copy.mcap', 'rb') as stream:
        metadata = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
    assert metadata['wmr_dualloop'] == {'config_yaml': 'a: 1'}
    assert 'rosbag2' in metadata


@pytest.mark.parametrize('cut', [0, 1, 7, 13, 26, 39])
def test_a_cut_file_keeps_every_complete_chunk(finished, tmp_path, cut):
    path, times = finished
    data = path.read_bytes()
    end = chunk_ends(path)[cut]
    for offset in (end, end + 5, end + 200):       # at, just after and inside the next chunk
        broken = tmp_path / f'broken{offset}.mcap'
        broken.write_bytes(data[:offset])
        fixed = tmp_path / f'fixed{offset}.mcap'
        result = recover(broken, fixed)
        assert not result.complete and result.stopped_at
        assert log_times(fixed) == times[:25 * (cut + 1)]
        with AnyReader([fixed]) as reader:
            assert reader.message_count == 25 * (cut + 1)


def test_damaged_chunk_ends_the_recovery_there(finished, tmp_path):
    path, times = finished
    data = bytearray(path.read_bytes())
    ends = chunk_ends(path)
    data[ends[9] + 60] ^= 0xFF                      # inside chunk 10: CRC or zstd fails
    broken = tmp_path / 'damaged.mcap'
    broken.write_bytes(bytes(data))
    result = recover(broken, tmp_path / 'fixed.mcap')
    assert result.messages == 250 and log_times(tmp_path / 'fixed.mcap') == times[:250]


def test_not_mcap_is_refused(tmp_path):
    bad = tmp_path / 'notes.txt'
    bad.write_text('hello')
    with pytest.raises(RecordingError, match='not an MCAP file'):
        recover(bad, tmp_path / 'out.mcap')
    with pytest.raises(RecordingError, match='cannot read'):
        recover(tmp_path / 'missing.mcap', tmp_path / 'out.mcap')
    with pytest.raises(RecordingError, match='two different files'):
        recover(bad, bad)


def test_stream_reader_yields_nothing_of_a_cut_chunk(finished, tmp_path):
    """The property recovery relies on: a chunk's messages come out only once it is whole."""
    path, _ = finished
    data = path.read_bytes()
    end = chunk_ends(path)[0]
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:end + 100])
    seen = 0
    with open(cut, 'rb') as stream:
        try:
            for record in StreamReader(stream).records:
                seen += type(record).__name__ == 'Message'
        except Exception:  # noqa: BLE001
            pass
    assert seen == 25
