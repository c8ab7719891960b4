"""Shipped scenario and campaign files (data)."""
