"""dfwopt: design synthesis for a downhole energy-storage flywheel, its magnetic bearings and the
proof-mass dampers of a drilling bottom-hole assembly (after Saeed, Texas A&M, 2012)."""
__version__ = "0.1.0"
