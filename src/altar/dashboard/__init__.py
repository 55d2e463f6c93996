"""Web mission control: an MCC client plus a small ASGI app serving one live page.

`altar dashboard --robot HOST:PORT` (docs/dashboard.md). `telemetry` is the page's view of the robot
(plain state), `link` the reconnecting MCC connection, `app` the Starlette app and its WebSocket,
`serve` runs it under uvicorn. The page and its vendored Leaflet/uPlot live in `static/`.
"""
