"""CLI command modules: each imports only typer at module level; heavy imports happen inside."""
