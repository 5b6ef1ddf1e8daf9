"""Simulated environments (extra ``[sim]``): ALOHA on gym-aloha's MuJoCo models."""
