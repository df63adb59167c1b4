"""What a command tells the user: terminal tables of a summary, its progress bar, and what an infeasible task leaves
behind."""
