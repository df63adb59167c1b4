"""What a command tells the user: terminal tables of a summary, and what an infeasible task leaves behind."""
