"""gluekit: laser-tracker scans of stringer panels in, robot sealing programs and QA reports out."""

__version__ = "0.1.0"
