"""The use cases behind the commands: plan, simulate or run one task into its folder (batch and ports call these)."""
