"""Look of the wizard: large calm type, one accent colour, a clear banner for simulated devices."""
from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

BASE_PT = 12

STYLE = """
QWidget { font-size: %(base)dpt; }
QLabel#pageText { color: #333; }
QLabel#fieldError { color: #b00020; font-weight: bold; }
QLabel#ok { color: #1e7a3c; font-weight: bold; }
QLabel#warn { color: #a15c00; font-weight: bold; }
QLabel#bad { color: #b00020; font-weight: bold; }
QLabel#banner { background: #ffb300; color: #222; font-weight: bold; padding: 6px 10px;
                border-radius: 4px; font-size: %(big)dpt; }
QLabel#countdown { font-size: %(huge)dpt; font-weight: bold; color: #1d4f91; }
QLabel#stepList { color: #555; font-size: 11pt; }
QLabel#hint { color: #555; font-size: 10pt; }
QLabel#verdict_green { background: #1e7a3c; color: white; font-weight: bold; padding: 4px 10px; border-radius: 3px; }
QLabel#verdict_amber { background: #c77800; color: white; font-weight: bold; padding: 4px 10px; border-radius: 3px; }
QLabel#verdict_red { background: #b00020; color: white; font-weight: bold; padding: 4px 10px; border-radius: 3px; }
QPushButton { padding: 6px 16px; }
QPushButton#record { background: #c62828; color: white; font-weight: bold; padding: 8px 24px;
                     border-radius: 4px; }
QPushButton#record:disabled { background: #e0a0a0; }
QLineEdit[invalid="true"], QDoubleSpinBox[invalid="true"] { border: 2px solid #b00020; }
""" % {"base": BASE_PT, "big": BASE_PT + 2, "huge": BASE_PT + 10}


def apply_style(app: QtWidgets.QApplication) -> None:
    """The wizard's style sheet on the whole application (again only if it changed: re-applying
    restyles every widget that exists, ~0.6 s once a few wizards were built, as in the tests)."""
    if app.styleSheet() != STYLE:
        app.setStyleSheet(STYLE)


def text_label(text: str, name: str = "pageText", wrap: bool = True) -> QtWidgets.QLabel:
    lab = QtWidgets.QLabel(text)
    lab.setObjectName(name)
    lab.setWordWrap(wrap)
    lab.setTextInteractionFlags(QtCore.Qt.TextSelectableByMouse)
    return lab


def set_state_label(label: QtWidgets.QLabel, text: str, state: str) -> None:
    """state: ok | warn | bad | pageText; restyles the label."""
    label.setText(text)
    label.setObjectName(state)
    label.style().unpolish(label)
    label.style().polish(label)


class PictureWidget(QtWidgets.QWidget):
    """Paints `painter_fn(painter, rect, **kw)` (from handcal.app.drawings) scaled to the widget."""

    def __init__(self, painter_fn, min_size=(220, 260), parent=None, **kw):
        super().__init__(parent)
        self.painter_fn = painter_fn
        self.kw = kw
        self.setMinimumSize(*min_size)
        self.setSizePolicy(QtWidgets.QSizePolicy.Preferred, QtWidgets.QSizePolicy.Expanding)

    def set_args(self, **kw) -> None:
        self.kw.update(kw)
        self.update()

    def paintEvent(self, event):
        p = QtGui.QPainter(self)
        p.fillRect(self.rect(), QtGui.QColor("white"))
        self.painter_fn(p, QtCore.QRectF(self.rect()), **self.kw)
        p.end()


class FitScrollArea(QtWidgets.QScrollArea):
    """A vertical scroll area whose content is never squeezed: the content widget gets at least the height
    its layout wants at the viewport's width (heightForWidth: wrapped labels, the glove check's bars), and
    scrolls when the page is lower than that. Never scrolls sideways."""

    def __init__(self, content: QtWidgets.QWidget, parent=None):
        super().__init__(parent)
        self.setWidgetResizable(True)
        self.setFrameShape(QtWidgets.QFrame.NoFrame)
        self.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarAlwaysOff)
        self.setWidget(content)
        content.installEventFilter(self)

    def fit(self) -> None:
        w = self.widget()
        lay = w.layout() if w is not None else None
        if lay is None:
            return
        width = self.viewport().width()
        need = lay.heightForWidth(width) if lay.hasHeightForWidth() else lay.minimumSize().height()
        need = max(need, lay.minimumSize().height())
        if w.minimumHeight() != need:
            w.setMinimumHeight(need)

    def eventFilter(self, obj, event):
        if obj is self.widget():
            if event.type() == QtCore.QEvent.Type.LayoutRequest:
                self.fit()
            elif event.type() == QtCore.QEvent.Type.Show:
                # resized while it was being shown (the page entered after a window resize): no Resize reached
                # its layout, which kept the former height (the glove check's bars 11 px short until a resize)
                lay = obj.layout()
                if lay is not None and lay.geometry() != obj.rect():
                    lay.setGeometry(obj.rect())
        return super().eventFilter(obj, event)

    def resizeEvent(self, event):
        super().resizeEvent(event)
        self.fit()


class BoundedScrollArea(FitScrollArea):
    """A FitScrollArea (its content never squeezed: it scrolls) that asks for the height its (word-wrapped)
    content needs at its width, up to `max_px`: more scrolls, what sits below keeps its room."""

    def __init__(self, content: QtWidgets.QWidget, max_px: int = 170, parent=None):
        self.max_px = max_px
        super().__init__(content, parent)

    def sizeHint(self):
        hint = super().sizeHint()
        w = self.widget()
        lay = w.layout() if w is not None else None
        if lay is None:
            return hint
        width = max(self.viewport().width(), 200)
        h = lay.heightForWidth(width) if lay.hasHeightForWidth() else w.sizeHint().height()
        return QtCore.QSize(hint.width(), min(h + 6, self.max_px))

    def fit(self) -> None:
        super().fit()
        self.updateGeometry()                 # new text or another width: ask again for its height
