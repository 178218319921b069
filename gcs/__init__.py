"""uavm-gcs: the ground client (missions, link, monitor)."""
