"""Paper-specific code (references, metrics, figures, analysis), kept out of the generic core."""
