"""retrace: teach-and-repeat navigation for skid-steer robots (Nourizadeh, Milford, Fischer)."""

__version__ = "0.1.0"
