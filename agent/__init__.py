"""One robot's brain, written once for every body: estimation (``agent.estimate``), control
(``agent.control``), the policies (``agent.policies``) and the loop that drives them
(``agent.brain``), with consensus over a Transport; ``agent.process`` is ``dias-agent``."""
