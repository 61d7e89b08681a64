"""Stamps read from CDR bytes: the grid's exact nanoseconds, and short bytes refused."""

import pytest

from auv_common import cdr
from auv_common.stamps import CdrError, stamp_from_cdr, stamp_or_none


def test_stamp_from_cdr_reads_either_byte_order():
    le = b'\x00\x01\x00\x00' + (3).to_bytes(4, 'little') + (500).to_bytes(4, 'little')
    be = b'\x00\x00\x00\x00' + (3).to_bytes(4, 'big') + (500).to_bytes(4, 'big')
    assert stamp_from_cdr(le) == stamp_from_cdr(be) == 3_000_000_500


@pytest.mark.parametrize('data', [b'', b'\x00\x01', b'\x00\x01\x00\x00\x07\x07\x07\x07\x07'])
def test_stamp_from_cdr_refuses_bytes_too_short_for_a_stamp(data):
    # the readers' error, so every node's unreadable-message path answers it
    with pytest.raises(cdr.CdrError, match='too short to hold a stamp'):
        stamp_from_cdr(data)
    assert CdrError is cdr.CdrError
    assert stamp_or_none(data) is None


def test_stamp_or_none_keeps_the_stamp_zero():
    assert stamp_or_none(b'\x00\x01\x00\x00' + bytes(8)) == 0
