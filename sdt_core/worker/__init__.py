"""The core as a separate process for the add-on: the request protocol, its handlers, and the serving loop."""
