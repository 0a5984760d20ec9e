"""What the tests share: small worlds and logs, message examples, in-process loops, drivers."""
