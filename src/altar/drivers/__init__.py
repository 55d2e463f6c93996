"""Device drivers: serial NMEA sensors (MB100 GPS, OS5000 compass) and the vehicle base."""
