"""Reading compliance logs: audit, deterministic replay, republishing, visual inspection."""
