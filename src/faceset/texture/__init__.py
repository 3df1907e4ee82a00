"""Backward texture mapping: the photo onto the fitted face, as a UV texture and an albedo."""
