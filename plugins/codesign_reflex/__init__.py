"""The reflex-based human walker (Song & Geyer 2015 style), its parameters and muscle groups."""
