"""Small pieces every layer shares: the errors and exit statuses, the strict config reader, the
tables, atomic outputs and progress lines."""
