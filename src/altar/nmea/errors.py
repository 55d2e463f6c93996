"""The one error the NMEA layer raises for bad input."""

from __future__ import annotations


class NmeaError(ValueError):
    """A line that is not a valid sentence; the message names the bad field or value."""


class UnsupportedSentence(NmeaError):
    """A well-formed sentence (checksum correct) of a type this package does not parse."""
