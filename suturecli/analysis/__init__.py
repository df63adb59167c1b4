"""How a joint motion (planned, simulated or measured) did against its plan: one set of metrics for every command."""
