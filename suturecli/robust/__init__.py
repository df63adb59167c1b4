"""`suture robust`: the chance that a stitch lands where planned, given what the set-up really knows (Monte Carlo
trials of drawn truths on the batch engine, and their statistics)."""
