"""The controller-side process: reference, control law, adaptation, compensation, trigger."""
