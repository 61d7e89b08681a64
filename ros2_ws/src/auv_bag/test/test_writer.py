"""The bag writer's own MCAP message path against mcap-python's."""

import pytest


@pytest.mark.parametrize('chunk_size', [1024, 1 << 20])
def test_the_fast_message_path_writes_the_bytes_mcaps_own_writer_writes(chunk_size):
    """Out-of-order log times, flushes mid-chunk, small and large chunks: the same file."""
    import io
    import random

    from mcap.writer import CompressionType
    from mcap.writer import Writer as McapWriter

    from auv_bag.writer import _ChunkedWriter

    rng = random.Random(chunk_size)
    msgs = [(rng.randrange(3), rng.randrange(10**12), bytes(rng.randrange(300)))
            for _ in range(2000)]

    def written(cls) -> bytes:
        f = io.BytesIO()
        w = cls(f, chunk_size=chunk_size, compression=CompressionType.ZSTD,
                enable_data_crcs=True)
        w.start(profile='ros2', library='test')
        schema = w.register_schema('std_msgs/msg/Int32', 'ros2msg', b'int32 data')
        channels = [w.register_channel(f'/t{i}', 'cdr', schema, {}) for i in range(3)]
        for k, (c, t, data) in enumerate(msgs):
            w.add_message(channels[c], t, data, t + 7, k)
            if k % 97 == 0:
                w.flush()
        w.finish()
        return f.getvalue()

    assert written(_ChunkedWriter) == written(McapWriter)
