"""`fleetsafe audit`: certification audit of MCAP compliance logs."""
