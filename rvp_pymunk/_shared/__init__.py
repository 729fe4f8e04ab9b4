"""Private helpers shared by every layer: atomic file output, validators, progress, types."""
