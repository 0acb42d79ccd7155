"""stiffmill.plugin -- the faces CAM tools talk to: the command line (and, later, the Zenoh service)."""
