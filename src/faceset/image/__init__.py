"""Images: file I/O and contact sheets (detection, landmarks and preprocessing come here too)."""
