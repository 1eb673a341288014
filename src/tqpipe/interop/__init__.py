"""Foreign formats into tqpipe's data contracts: lisainstrument files."""
