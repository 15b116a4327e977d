"""The wizard's pages: thin views that call `handcal.app.controller.WizardController` only."""
