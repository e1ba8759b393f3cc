"""Reports over run logs: summary metrics, figures and files. Imports core and sim."""
