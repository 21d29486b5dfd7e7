"""The agents' contract: messages and their wire form, key expressions, the run descriptor,
and the agreement on a live channel change."""
