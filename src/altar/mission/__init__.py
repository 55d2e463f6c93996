"""Mission control, whatever the protocol: the sans-IO session core both servers stand on."""
