"""RTK corrections: RTCM3 framing (CRC-24Q), GPS_RTCM_DATA reassembly, correction age, and the
NTRIP client and forwarder that bring them to the GPS receiver."""
