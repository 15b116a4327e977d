"""The wizard's pages: thin views over the services of `handcal.app.controller.WizardController`
(`controller.devices`, `controller.takes`, ...); they never touch a device, a file or another page."""
