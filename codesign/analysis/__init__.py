"""Pure analysis of episode records (metrics), the human validations, and the report."""
