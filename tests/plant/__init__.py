"""Clean-room simulator of the CV013/CV014 belt-feeder drive and its recording suite (see README.md)."""
