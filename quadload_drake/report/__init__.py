"""What a mission leaves for people to read: the figures, the mission report, the Meshcat page
and the diagram graphs."""
