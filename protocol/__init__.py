"""The contract between quadteam's processes: key expressions, messages, codec, session configuration.

It imports none of the process packages (simulator, coordinator, robot_agent, quadteam).
"""
