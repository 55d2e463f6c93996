"""Regressions found by `make fuzz`."""

from __future__ import annotations

import pytest

from altar.nmea import NmeaDecoder, NmeaError, frame, parse_sentence


def test_latitude_without_longitude_is_a_counted_bad_sentence_not_a_crash():
    line = frame("GPGGA,131745.00,,,00130.499476,W,4,10,0.8,35.655,M,47.290,M,3.0,1000")
    with pytest.raises(NmeaError, match="latitude"):
        parse_sentence(line)
    decoder = NmeaDecoder()
    decoder.feed(line + frame("GPGGA,131745.00,5700.88,N,00959.16,E,4,10,0.8,35.6,M,47.2,M,,"))
    assert decoder.counts.bad == 1 and decoder.counts.sentences == 1
