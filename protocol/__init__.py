"""MAVLink 2 dialect and sans-I/O microservices shared by the fleet and the GCS."""
