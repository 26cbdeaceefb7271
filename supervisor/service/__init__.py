"""The supervisor service: fleet config, zenoh transport, decision loop and watchdog."""
