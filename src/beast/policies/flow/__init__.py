"""Flow and BEAST-Flow: conditional flow matching on action chunks or on continuous BEAST tokens."""

from beast.policies.flow.configuration_flow import BeastFlowConfig, FlowConfig
from beast.policies.flow.modeling_flow import FlowPolicy

__all__ = ["BeastFlowConfig", "FlowConfig", "FlowPolicy"]
