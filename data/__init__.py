"""Data shipped with Primer: goal presets and plans per env (`presets/`), and its defaults."""
