"""A serial port's read, cancelled as its bytes arrive, is cancelled (the driver stops)."""

from __future__ import annotations

import asyncio
import os
import pty

from altar.drivers.serial_port import SerialPort


def test_a_read_cancelled_while_bytes_arrive_is_cancelled():
    # asyncio.wait_for (Python 3.11) swallowed a cancellation racing the read's wake-up: the
    # driver's task read on, and `altar robot` hung on SIGTERM in about 1 stop in 10 here.
    async def main() -> int:
        master, slave = pty.openpty()
        port = SerialPort(os.ttyname(slave), 9600, lambda: 0.0)
        port.open()
        stuck = 0
        try:
            for _ in range(30):

                async def reader() -> None:
                    while True:
                        await port.read(0.05)

                async def writer() -> None:
                    while True:  # bytes at every loop turn: the wake-up races the cancel
                        os.write(master, b"$GPGGA\r\n")
                        await asyncio.sleep(0)

                w = asyncio.create_task(writer())
                r = asyncio.create_task(reader())
                for _ in range(3):
                    await asyncio.sleep(0)
                r.cancel()
                done, _ = await asyncio.wait({r}, timeout=2.0)
                w.cancel()
                if not done:
                    stuck += 1
                    r.cancel()
                    await asyncio.wait({r}, timeout=2.0)
        finally:
            port.close()
            os.close(master)
            os.close(slave)
        return stuck

    assert asyncio.run(main()) == 0
