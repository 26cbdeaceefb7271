"""Operator stops: fleet, zone and drone stops that are latched until an explicit release.

`latch` is the pure model (scopes, the latch, who must stop and how), `envelope` the signed
wire messages. Both use the standard library only: the shim on a drone loads them without
numpy, and obeys stops with no supervisor alive.
"""
