"""Every PNG the project draws, in one convention (`kit`), drawn in a forked second process (`pool`)."""
