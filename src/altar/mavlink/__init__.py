"""The MAVLink 2 endpoint: the robot as an ArduPilot-compatible rover for ground stations.

pymavlink's generated `common` dialect is the codec (frames, CRC extra, signing); the endpoint's
logic is the sans-IO `vehicle.MavlinkVehicle` on the shared mission-control session, and
`endpoint.MavlinkEndpoint` only moves bytes over UDP/TCP.
"""
