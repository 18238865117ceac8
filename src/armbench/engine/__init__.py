"""The engine: compiled loops specialised to a plant and a law, and the Python loop."""
